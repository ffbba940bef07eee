"""FMPy 0.3.32's container binary answers fmi2SetDebugLogging with fmi2Error ("Function is
not implemented", its Rust source, native/container-fmu/src/fmi2.rs), so a host that calls
it before anything else (FMI++ does) refuses the container. The container has nothing to log
by category, so the function's first instruction is made ``xor eax, eax; ret``: it returns
fmi2OK (0) and does nothing, in the ELF (linux64) and PE (win64) builds alike, both x86-64.
The symbol is found through the library's own dynamic symbol or export table; a binary
without it is left as it is."""

from __future__ import annotations

import struct

RETURN_OK = b"\x31\xc0\xc3"  # xor eax, eax; ret (the status is an int, in eax on both ABIs)
SYMBOL = b"fmi2SetDebugLogging"


def _elf_offset(data: bytes, name: bytes) -> int | None:
    """The file offset of a function ``name`` in a 64-bit little-endian ELF's .dynsym."""
    from fmus.lidar_esc_fmi import elf_symbols

    sections, symbols = elf_symbols(data, 11)  # SHT_DYNSYM
    for at, index, value in symbols:
        if 0 < index < len(sections) and data.startswith(name + b"\0", at):
            _, _, _, addr, offset, *_ = sections[index]
            return value - addr + offset
    return None


def _pe_offset(data: bytes, name: bytes) -> int | None:
    """The file offset of exported function ``name`` in a PE32+ (x86-64) DLL."""
    if data[:2] != b"MZ":
        return None
    pe, = struct.unpack_from("<I", data, 0x3C)
    if data[pe:pe + 4] != b"PE\0\0":
        return None
    count, = struct.unpack_from("<H", data, pe + 6)
    optional_size, = struct.unpack_from("<H", data, pe + 20)
    optional = pe + 24
    if struct.unpack_from("<H", data, optional)[0] != 0x20B:  # PE32+
        return None
    export_rva, export_size = struct.unpack_from("<II", data, optional + 112)
    table = optional + optional_size
    sections = [struct.unpack_from("<IIII", data, table + 40 * i + 8) for i in range(count)]

    def offset(rva: int) -> int | None:
        for vsize, vaddr, raw_size, raw_ptr in sections:
            if vaddr <= rva < vaddr + max(vsize, raw_size):
                return rva - vaddr + raw_ptr
        return None

    base = offset(export_rva)
    if base is None:
        return None
    n_names, functions, names, ordinals = struct.unpack_from("<IIII", data, base + 24)
    for i in range(n_names):
        at = offset(struct.unpack_from("<I", data, offset(names) + 4 * i)[0])
        if data.startswith(name + b"\0", at):
            ordinal, = struct.unpack_from("<H", data, offset(ordinals) + 2 * i)
            rva, = struct.unpack_from("<I", data, offset(functions) + 4 * ordinal)
            if export_rva <= rva < export_rva + export_size:  # a forwarder, not code
                return None
            return offset(rva)
    return None


def answer_debug_logging(data: bytes) -> bytes:
    """The binary with fmi2SetDebugLogging returning fmi2OK (unchanged if not found)."""
    at = _elf_offset(data, SYMBOL)
    if at is None:
        at = _pe_offset(data, SYMBOL)
    if at is None:
        return data
    return data[:at] + RETURN_OK + data[at + len(RETURN_OK):]

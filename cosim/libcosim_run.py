"""Run an SSP in libcosim (Open Simulation Platform) and return time series, for comparison."""

from __future__ import annotations

import ctypes

import numpy as np


def _samples(observer, slave: int, ref: int, count: int, real: bool):
    """(times in s, values) of one time series, all ``count`` samples from step 0.

    libcosimpy's ``time_series_*_samples`` trims its arrays by counting zero step numbers, so
    it always drops one sample (step 0 is a real sample); this calls libcosim's C function
    the same way and keeps what it says it retrieved.
    """
    from libcosimpy._internal import libcosimc, wrap_function
    from libcosimpy.CosimObserver import CosimObserver

    c_type = ctypes.c_double if real else ctypes.c_int
    get = wrap_function(
        lib=libcosimc(),
        funcname=f"cosim_observer_slave_get_{'real' if real else 'integer'}_samples",
        argtypes=[ctypes.POINTER(CosimObserver), ctypes.c_int, ctypes.c_uint32, ctypes.c_int64,
                  ctypes.c_size_t, c_type * count, ctypes.c_int64 * count,
                  ctypes.c_int64 * count],
        restype=ctypes.c_int64)
    values, steps, times = (c_type * count)(), (ctypes.c_int64 * count)(), \
        (ctypes.c_int64 * count)()
    got = get(observer._CosimObserver__ptr, slave, ref, 0, count, values, steps, times)
    if got < 0:
        raise RuntimeError(f"libcosim returned no samples for slave {slave}, reference {ref}")
    return np.array(times[:got]) / 1e9, np.array(values[:got], dtype=float)


def run_ssp_in_libcosim(ssp: str, stop_time: float, step: float,
                        variables: list[tuple[str, str]]) -> dict[str, np.ndarray]:
    """Real time series of ``variables`` ('instance', 'variable') over [0, stop_time]."""
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.WARNING)
    ns = round(step * 1e9)
    ex = CosimExecution.from_ssp_file(ssp_path=str(ssp), step_size=ns)
    index = {s.name.decode(): s.index for s in ex.slave_infos()}
    refs = {n: {v.name.decode(): v.reference for v in ex.slave_variables(slave_index=i)}
            for n, i in index.items()}
    observer = CosimObserver.create_time_series()
    ex.add_observer(observer=observer)
    for comp, var in variables:
        observer.start_time_series(slave_index=index[comp], value_reference=refs[comp][var],
                                   variable_type=CosimVariableType.REAL)
    n = round(stop_time / step)
    ex.simulate_until(target_time=n * ns)
    out = {}
    for comp, var in variables:
        out["time"], out[f"{comp}.{var}"] = _samples(observer, index[comp], refs[comp][var],
                                                     n + 1, real=True)
    return out


def run_fmu_in_libcosim(fmu: str, name: str, values: dict[str, object], stop_time: float,
                        step: float) -> dict[str, np.ndarray]:
    """One FMU alone in libcosim, with ``values`` as initial values; Real and Integer output
    time series (one sample per macro step)."""
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.WARNING)
    ns = round(step * 1e9)
    ex = CosimExecution.from_step_size(step_size=ns)
    index = ex.add_local_slave(local_slave=CosimLocalSlave(fmu_path=str(fmu), instance_name=name))
    infos = {v.name.decode(): v for v in ex.slave_variables(slave_index=index)}
    setters = {CosimVariableType.REAL: ex.real_initial_value,
               CosimVariableType.INTEGER: ex.integer_initial_value,
               CosimVariableType.BOOLEAN: ex.boolean_initial_value,
               CosimVariableType.STRING: ex.string_initial_value}
    for var, value in values.items():
        info = infos[var]
        setters[CosimVariableType(info.type)](slave_index=index, variable_reference=info.reference,
                                              value=value)
    observer = CosimObserver.create_time_series()
    ex.add_observer(observer=observer)
    watched = {n: v for n, v in infos.items() if v.causality == 2 and CosimVariableType(v.type)
               in (CosimVariableType.REAL, CosimVariableType.INTEGER)}
    for v in watched.values():
        observer.start_time_series(slave_index=index, value_reference=v.reference,
                                   variable_type=CosimVariableType(v.type))
    n = round(stop_time / step)
    ex.simulate_until(target_time=n * ns)
    out = {}
    for var, v in watched.items():
        real = CosimVariableType(v.type) == CosimVariableType.REAL
        out["time"], out[f"{name}.{var}"] = _samples(observer, index, v.reference, n + 1, real)
    return out

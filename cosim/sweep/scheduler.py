"""Connecting a sweep to a running Dask scheduler, and what that trusts.

A Dask client unpickles what the scheduler sends, from the first reply of its handshake on
(``distributed.protocol.core.loads`` unpickles every ``__Pickled__`` frame whatever its
``deserialize`` flag), before this program could look at it. So whoever answers at the
scheduler's address can run code in the sweep's process; nothing in the client can prevent
it. What can: TLS with certificates (``tls://``), so that only a scheduler holding a
certificate signed by your CA gets that far, or a scheduler you trust like your own account
on a network path you trust. A plain ``tcp://`` address is therefore refused unless
``trust`` says so, loopback included: any account on the machine can listen on a loopback
port before your scheduler does.

Any failure to connect, of a peer that is not a scheduler or of Dask's own settings, is one
line (a ConfigError), and the whole connection has a deadline.
"""

from __future__ import annotations

import contextlib
import logging
import sys
import threading
from dataclasses import dataclass
from pathlib import Path

from cosim.errors import ConfigError, PeerFailedError, brief

CONNECT_S = 10.0  # the whole connection: TCP, TLS, Dask's handshake and its first replies
WARNING = ("note: {address} is a plain-TCP Dask scheduler: it, and anyone who can answer at "
           "that address, can run code as you in this process; use tls:// with certificates "
           "unless you trust it and the network path to it like your own account")
# Dask settings the connection parses, with the environment variable that sets each.
_TIMEDELTAS = ("distributed.comm.timeouts.connect", "distributed.comm.timeouts.tcp",
               "distributed.scheduler.idle-timeout", "distributed.comm.retry.delay.min",
               "distributed.comm.retry.delay.max")


@dataclass(frozen=True)
class Scheduler:
    """Where a sweep's scheduler is and how to trust it."""

    address: str
    tls_ca_file: str | None = None
    tls_cert: str | None = None
    tls_key: str | None = None
    trust: bool = False  # a plain tcp:// scheduler is trusted like the user's own account

    @property
    def scheme(self) -> str:
        return self.address.split("://", 1)[0] if "://" in self.address else "tcp"


def security(spec: Scheduler):
    """The Dask ``Security`` for ``spec`` (None for a trusted plain-TCP scheduler), or a
    ConfigError before anything connects."""
    where = f"--scheduler {brief(spec.address, 80)}"
    if spec.scheme == "tcp":
        if not spec.trust:
            raise ConfigError(f"{where}: a plain-TCP Dask scheduler can run code in this "
                              "process (Dask unpickles what it sends, before any check); use "
                              "tls:// with --tls-ca-file, --tls-cert and --tls-key, or add "
                              "--trust-scheduler if you trust it and the network path to it "
                              "like your own account")
        return None
    if spec.scheme != "tls":
        raise ConfigError(f"{where}: the address must be tls://HOST:PORT (or tcp://HOST:PORT "
                          "with --trust-scheduler)")
    import dask
    from distributed.security import Security

    given = {"tls_ca_file": spec.tls_ca_file, "tls_client_cert": spec.tls_cert,
             "tls_client_key": spec.tls_key}
    config = {"tls_ca_file": "distributed.comm.tls.ca-file",
              "tls_client_cert": "distributed.comm.tls.client.cert",
              "tls_client_key": "distributed.comm.tls.client.key"}
    flags = {"tls_ca_file": "--tls-ca-file", "tls_client_cert": "--tls-cert",
             "tls_client_key": "--tls-key"}
    files = {k: v or dask.config.get(config[k], None) for k, v in given.items()}
    for k in ("tls_ca_file", "tls_client_cert"):
        if not files[k]:
            raise ConfigError(f"{where}: tls:// needs {flags[k]} (or Dask's {config[k]})")
    for k, value in files.items():
        if value and not Path(value).is_file():
            raise ConfigError(f"{where}: {flags[k]} {brief(value, 80)}: no such file")
    try:
        return Security(require_encryption=True, **{k: v for k, v in files.items() if v})
    except Exception as exc:  # noqa: BLE001 - a bad certificate or key, as Dask says
        raise ConfigError(f"{where}: the TLS settings are not usable ({_said(exc)})") from None


def check_settings() -> None:
    """Dask's settings that a cluster or a connection parses, each named if unreadable."""
    import dask
    from dask.utils import parse_timedelta

    for key in _TIMEDELTAS:
        value = dask.config.get(key, None)
        if value is None:
            continue
        try:
            parse_timedelta(value)
        except (KeyError, ValueError, TypeError):
            env = "DASK_" + key.upper().replace(".", "__").replace("-", "_")
            raise ConfigError(f"Dask setting {key} = {brief(value)} is not a duration (set by "
                              f"{env} or a Dask config file); use a value such as 30s") \
                from None


def connect(spec: Scheduler, timeout: float | None = None):
    """A ``distributed.Client`` of the scheduler, within ``timeout`` seconds (``CONNECT_S``),
    or one line."""
    from distributed import Client

    timeout = CONNECT_S if timeout is None else timeout
    sec = security(spec)
    check_settings()
    where = f"--scheduler {brief(spec.address, 80)}"
    outcome: dict = {}

    def attempt() -> None:
        try:
            outcome["client"] = Client(spec.address, timeout=f"{timeout}s", security=sec)
        except BaseException as exc:  # noqa: BLE001 - reported below, in one line
            outcome["error"] = exc

    # Dask's own timeout does not cover its handshake: a peer that accepts and stays silent
    # would hold the client forever; the thread is abandoned (a daemon) after the deadline.
    thread = threading.Thread(target=attempt, name="dask-connect", daemon=True)
    thread.start()
    thread.join(1.5 * timeout)
    if thread.is_alive():
        raise ConfigError(f"{where}: no Dask scheduler answered within {1.5 * timeout:g} s "
                          "(the peer accepted the connection and said nothing a scheduler "
                          "says)")
    if "error" in outcome:
        exc = outcome["error"]
        if isinstance(exc, OSError):
            why = f"cannot connect ({_said(exc)})"
        else:
            why = f"the peer is not a Dask scheduler, or not one this Dask can speak to " \
                  f"({_said(exc)})"
        raise ConfigError(f"{where}: {why}; start one with `dask scheduler` and "
                          "`dask worker ADDRESS --nthreads 1`")
    if spec.scheme == "tcp":
        print(WARNING.format(address=spec.address), file=sys.stderr)
    return outcome["client"]


@contextlib.contextmanager
def session(spec: Scheduler):
    """A client of the scheduler for the ``with`` block. Dask's own log lines (tracebacks of
    a peer that misbehaves) are silenced meanwhile; a failure after connecting is one line
    (``PeerFailedError``), and closing never waits long or fails the sweep."""
    logs = [logging.getLogger(name) for name in list(logging.Logger.manager.loggerDict)
            if name == "distributed" or name.startswith("distributed.")]
    levels = [log.level for log in logs]
    for log in logs:
        log.setLevel(logging.CRITICAL + 1)
    try:
        client = connect(spec)
        try:
            yield client
        except (KeyboardInterrupt, ConfigError):
            raise
        except Exception as exc:  # noqa: BLE001 - whatever the peer made Dask raise
            raise PeerFailedError(f"--scheduler {brief(spec.address, 80)}: the scheduler "
                                  f"failed during the sweep ({_said(exc)}); the runs that "
                                  "finished are kept, and the same command resumes the "
                                  "others") from None
        finally:
            with contextlib.suppress(Exception):
                client.close(timeout=2)
            client.status = "closed"  # a close that failed is not tried again at exit
    finally:
        for log, level in zip(logs, levels, strict=True):
            log.setLevel(level)


def _said(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text[:160]}" if text else type(exc).__name__

"""Run an SSP in libcosim (Open Simulation Platform) and return time series, for comparison."""

from __future__ import annotations

import numpy as np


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
        steps, times, values = observer.time_series_real_samples(
            slave_index=index[comp], value_reference=refs[comp][var], from_step=0,
            sample_count=n + 1)
        out[f"{comp}.{var}"] = np.array(values)
        out["time"] = np.array(times) / 1e9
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
        sample = (observer.time_series_real_samples if CosimVariableType(v.type)
                  == CosimVariableType.REAL else observer.time_series_integer_samples)
        _, _, values_ = sample(slave_index=index, value_reference=v.reference, from_step=0,
                               sample_count=n + 1)
        out[f"{name}.{var}"] = np.array(values_, dtype=float)
    return out

"""The facts the monitoring rules reason over.

Numbers are computed outside the rules (the monitoring criterion h, the
identification, the design); the rules decide what they mean.  Working memory
stays small: one Settings, one Tracker, one Controller, and the transient
facts of the packet being processed, which the rules retract once handled.
"""

from typing import Any, Sequence

from cmr_kb.kb.schema import MonitoringSettings
from cmr_kb.rules.experta_adapter import Fact

__all__ = [
    "Settings",
    "Tracker",
    "Controller",
    "Packet",
    "Drift",
    "Request",
    "Identification",
    "Design",
    "Pending",
    "Changes",
    "Hold",
    "FACT_TYPES",
    "settings_fact",
    "no_changes",
    "initial_fields",
    "initial_facts",
]


class Settings(Fact):
    """Thresholds from the knowledge file's [monitoring] table, and ``outside_model_space``
    ("keep" or "best": what an identification without a match within epsilon leads to)."""


class Tracker(Fact):
    """Monitor state: ``suspect`` packets beyond tolerance in a row, ``bad`` bad packets in a row,
    ``outlier`` 1 while a single gross outlier waits for confirmation, ``identifying``,
    ``drifting`` packets in a row whose frequency residual is beyond its tolerance."""


class Drift(Fact):
    """The frequency-only residual of a good packet against the model in use: ``residual``
    (mean relative error measured / model - 1), the packet's ``h``, ``t`` [s]."""


class Controller(Fact):
    """The controller in use: ``model`` it was designed for, ``since`` the time it was swapped in [s]."""


class Packet(Fact):
    """One measured packet: ``seq``, ``t`` [s], ``h`` (the monitoring criterion), ``status`` ok/bad, ``reason``."""


class Request(Fact):
    """Work the rules ask the monitor to do: ``kind`` identify, design, swap or probe."""


class Identification(Fact):
    """Result of the identification cycle: ``model``, ``J``, ``match`` (J <= epsilon), ``cached``
    (a gain for this model and a parameter set within the cache tolerance exists),
    ``differs_from_in_use`` and ``differs_from_pending`` (the model or its identified
    parameters, beyond the cache tolerance, are not those of the controller in use / the one
    waiting for the dwell time)."""


class Design(Fact):
    """Result of a controller design: ``model``, ``ok``, ``stable`` (closed loop on the identified
    model), ``current_unstable`` (the controller in use is unstable on it), ``t`` [s], ``reason``."""


class Pending(Fact):
    """A designed controller waiting for the dwell time to pass: ``model``.  At most one: a newer
    design replaces it, and packets are judged against it (the model that will be in use)."""


class Changes(Fact):
    """Changes of the identified structure within the last ``change_window`` seconds: ``model``
    (identifications that returned another model than the one before), and one count per slot
    of the file's distinguishing characteristics (``right``: how often the tip condition changed).
    A declarative rule counts with it how often something comes and goes."""


class Hold(Fact):
    """A declarative ``hold_swap`` rule holds controller swaps while its conditions hold: ``rule``."""


FACT_TYPES = {
    cls.__name__: cls
    for cls in (Settings, Tracker, Controller, Packet, Drift, Request, Identification, Design, Pending, Changes, Hold)
}


def no_changes(characteristic_slots: Sequence[str]) -> Changes:
    """The Changes fact before any identification: every count 0."""
    return Changes(model=0, **{slot: 0 for slot in characteristic_slots})


def settings_fact(monitoring: MonitoringSettings) -> Settings:
    """The Settings fact of a knowledge file's ``[monitoring]`` table (a MonitoringSettings)."""
    m = monitoring
    return Settings(
        tolerance=m.tolerance,
        persistence=m.persistence,
        hysteresis=m.hysteresis,
        dwell_time=m.dwell_time,
        outlier_bound=m.outlier_bound,
        probe_after=m.probe_after,
        outside_model_space=m.outside_model_space,
        frequency_tolerance=m.frequency_tolerance,
        change_window=m.change_window,
    )


def initial_fields(model: str, change_slots: Sequence[str] = ()) -> dict[str, dict[str, Any]]:
    """The fields of the facts a monitor starts from, by fact type, besides Settings.

    A fresh Tracker (nothing suspect, bad or outlying, no identification running,
    no drift), the Controller designed for ``model``, in use since before any
    packet (t = -1e300 s, so the dwell time has passed), and Changes with every
    count 0 for the characteristic slots ``change_slots``.
    """
    return {
        "Tracker": dict(suspect=0, bad=0, outlier=0, identifying=False, drifting=0),
        "Controller": dict(model=model, since=-1e300),
        "Changes": no_changes(change_slots).as_dict(),
    }


def initial_facts(monitoring: MonitoringSettings, model: str, change_slots: Sequence[str] = ()) -> list[Any]:
    """The facts a monitor declares before its first packet, in declaration order:
    Settings from ``monitoring`` (a MonitoringSettings), then those of :func:`initial_fields`."""
    fields = initial_fields(model, change_slots)
    return [
        settings_fact(monitoring),
        Tracker(**fields["Tracker"]),
        Controller(**fields["Controller"]),
        Changes(**fields["Changes"]),
    ]

"""Layer 4: control-sharing schemes.

A scheme is a small strict state machine plus, for each state, a coupling configuration: which
torque law acts on the wheel and with which gains, what drives the road wheels, whether the
automation holds authority, what the dashboard shows and what the button does. Schemes never know
which driver (synthetic or human) is at the wheel; they react only to events (button presses,
the automation's own requests) and to measured signals.
"""

from sharedsteer.schemes.base import Coupling, Scheme, SchemeEvent, TransitionError
from sharedsteer.schemes.ids import SCHEME_IDS

__all__ = ["Coupling", "Scheme", "SchemeEvent", "TransitionError", "SCHEME_IDS", "make_scheme"]


def __getattr__(name: str):
    """``make_scheme``, loaded on first use (PEP 562); any other missing name raises AttributeError.

    The registry needs the torque laws and through them numba (about 0.4 s): importing the
    package for its identifiers (the command line's ``--scheme`` choices) does not load it.
    """
    if name == "make_scheme":
        # lazy: the registry imports automation.torque and numba; SCHEME_IDS and base need neither
        from sharedsteer.schemes.registry import make_scheme

        return make_scheme
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

"""Exception types shared by every part of alignlab."""

from __future__ import annotations


class ConfigError(ValueError):
    """Bad user input (scenario file, option, command line).

    The message names the key path, the bad value and what is allowed, e.g.
    ``imu.gyro.arw_dpsh must be >= 0, got -0.1``.  The command line prints it
    on one line (prefixed with the file name) and exits with status 2.
    """

    def __init__(self, message: str, key: str | None = None):
        super().__init__(message)
        self.key = key


class SimulationError(RuntimeError):
    """The physics diverged or MuJoCo raised a warning: never silently NaN."""


class PhysicsGuardError(SimulationError):
    """The vehicle left the envelope its physics and its driver are built for (capsized, flipped,
    airborne, sliding, crashed, exploding state): the run stops rather than produce a truth that
    no real vehicle would (dm_control's ``PhysicsError`` is the model).

    Attributes
    ----------
    kind : str -- the vehicle kind; t_s : float -- simulated time of the first offending state, s
    cause : str -- ``capsized`` | ``flipped`` | ``airborne`` | ``sliding`` | ``crashed`` | ``exploding``
    detail : str -- the quantity, its value and the limit it passed
    """

    def __init__(self, kind: str, t_s: float, cause: str, detail: str):
        super().__init__(f"{kind}: physics guard at t = {t_s:.3f} s: {cause} ({detail})")
        self.kind, self.t_s, self.cause, self.detail = kind, float(t_s), cause, detail

    def __reduce__(self):  # picklable (a Monte Carlo worker process sends it back)
        return type(self), (self.kind, self.t_s, self.cause, self.detail)

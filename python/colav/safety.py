"""colav's safety layer for any controller: the filter, the backup's gate and the shield on a
state measured outside the simulator (docs/usage.md, "Deploying")."""

from . import _colav
from .overrides import override_texts


class SafetyLayer:
    """The safety layer with the settings of ``setting`` (i..v) and ``overrides`` (a mapping or
    a list of ``"section.key=value"``, as ``--set`` takes them), by default as ``colav eval``
    runs it: the filter, the backup's gate and the shield on.

    ``decide(q, qd, command, obstacle=None, obstacle_velocity=None, age=0.0)`` takes the arm's
    joint angles (rad) and velocities (rad/s), a normalised command (a value of 1 is the joint's
    ``env.velocity_bound``), the obstacle's centre as sensed (metres, the robot's base frame;
    ``None`` when the track is lost, and then the arm brakes), its velocity if known, and the
    seconds from the sensing to when the command takes effect. It returns a dict:
    ``command`` (normalised) and ``joint_velocity`` (rad/s) to send, ``intervention`` (``none``,
    ``filter``, ``gate``, ``limits``, ``evade`` or ``brake``: the last stage that changed it),
    ``shield_margin`` and ``separation_margin`` (metres).

    The shield's guarantee (the arm at rest before the obstacle can touch it) holds while the
    obstacle moves no faster than ``obstacle.speed`` and ``age`` is not understated.
    """

    def __init__(self, setting="iv", overrides=None, **more):
        self._core = _colav.SafetyLayer(setting, override_texts(overrides, more))

    def decide(self, q, qd, command, obstacle=None, obstacle_velocity=None, age=0.0):
        return self._core.decide(q, qd, command, obstacle, obstacle_velocity, age)

    @property
    def config_toml(self):
        """The full configuration it decides with, as TOML."""
        return self._core.config_toml

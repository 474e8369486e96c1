"""The node's parameters at run time: declared from the one table, validated, swapped whole.

Start-up reads every parameter (a scenario's plant replaces the physics), refuses a bad set with
the reason naming the field, and later changes are validated together before rclpy applies them;
the loop takes a validated change between two steps (`take`), never half of one.
"""
import difflib
import threading
from typing import Any, Optional

from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node

from ..scenario import Scenario, ScenarioError
from . import parameters
from .parameters import Settings


class StartupError(Exception):
    """A bad start-up configuration: one line naming the parameter and the reason."""


def unknown_overrides(node: Node) -> Optional[str]:
    """Why the parameters given to the node are wrong, or None.

    A name given on the command line or in a params file that the node does not declare
    (rclpy would silently ignore it), with the closest declared name.
    """
    # rclpy keeps the overrides for this node (-p, --params-file, for its name or /**) here.
    given = getattr(node, '_parameter_overrides', {})
    unknown = sorted(name for name in given if not node.has_parameter(name))
    if not unknown:
        return None
    declared = [spec.name for spec in parameters.SPECS]
    close = difflib.get_close_matches(unknown[0], declared, n=1)
    hint = f' (did you mean `{close[0]}`?)' if close else ''
    more = f' and {len(unknown) - 1} more' if len(unknown) > 1 else ''
    return (f'parameter `{unknown[0]}`{more} is not a sim_node parameter{hint}: it would be '
            'ignored; see docs/ros_interface.md for the declared ones')


class SettingsIntake:
    """Declares the parameters on `node`, validates every change, hands the loop new Settings.

    Attributes
    ----------
    current : Settings
        The settings in effect (the loop thread swaps a change in between steps).
    scenario : Scenario or None
        The scenario played (the `scenario` parameter), whose plant set the physics.
    """

    def __init__(self, node: Node) -> None:
        self._node = node
        for spec in parameters.SPECS:
            node.declare_parameter(spec.name, spec.default, spec.descriptor())
        reason = unknown_overrides(node)
        if reason is not None:
            raise StartupError(reason)
        values = self._read()
        self.scenario: Optional[Scenario] = None
        if values['scenario']:
            values = self._scenario_values(values)
        reason = parameters.check(values)
        if reason is not None:
            raise StartupError(f'invalid parameters: {reason}')
        node.add_on_set_parameters_callback(self._check)
        node.add_post_set_parameters_callback(self._changed)
        self.current: Settings = parameters.settings(values)
        self._lock = threading.Lock()
        self._pending: Optional[Settings] = None

    def _scenario_values(self, values: dict[str, Any]) -> dict[str, Any]:
        """The parameters a scenario sets: its plant, lockstep, one command per period."""
        try:
            self.scenario = Scenario.load(values['scenario'])
        except ScenarioError as error:
            raise StartupError(str(error)) from None
        return parameters.scenario_values(values, self.scenario)

    def _read(self) -> dict[str, Any]:
        return {spec.name: self._node.get_parameter(spec.name).value
                for spec in parameters.SPECS}

    def _check(self, changed: list) -> SetParametersResult:
        if self.scenario is not None:
            return SetParametersResult(successful=False, reason=(
                f'sim_node plays the scenario {self.scenario.name!r}: its parameters are the '
                f"scenario's for the whole run (not `{changed[0].name}` now); change them in "
                'the scenario file (inputs.parameters changes the plant during a run)'))
        values = self._read()
        values.update({p.name: p.value for p in changed})
        reason = parameters.check(values)
        if reason is not None:
            return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    def _changed(self, changed: list) -> None:
        with self._lock:  # the loop takes it under the same lock: no update is lost
            self._pending = parameters.settings(self._read())

    def take(self) -> Optional[Settings]:
        """The validated change waiting for the next step, or None (no lock unless one waits)."""
        if self._pending is None:
            return None
        with self._lock:
            pending, self._pending = self._pending, None
        return pending

    def swap(self, new: Settings) -> Settings:
        """Put `new` in effect; return the settings it replaces."""
        old, self.current = self.current, new
        return old

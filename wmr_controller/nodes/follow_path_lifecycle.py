"""``path_publisher`` as a managed node (rclpy.lifecycle), as Nav2's lifecycle_manager drives
its controller_server through ``<node>/change_state``.

- configure: checks the follow_path.* values (each law of ``follow_path.controller_laws``
  known) and creates the ``follow_path`` action server; a failure says why and leaves the
  node unconfigured;
- activate: goals are accepted; deactivate: no more goals (rejected, as Nav2's inactive
  server does), the active one ends aborted and the robot brakes to rest on its path;
- cleanup, shutdown, error: the server destroyed.

The reference windows are published in every state: a deactivated server leaves the robot
at rest on its path, not without a reference. ``lifecycle`` false (the default): no lifecycle
services, configured and activated as the node starts (a failure ends the node with the
reason), so ``ros2 run`` and scripts/run_closed_loop.sh need no manager.
"""

from __future__ import annotations

from rclpy.lifecycle import LifecycleNodeMixin, TransitionCallbackReturn

from wmr_controller.common.errors import ConfigError
from wmr_controller.laws.registry import LAW_TYPES
from wmr_controller.nodes.follow_path_server import FollowPathServer

SUCCESS, FAILURE = TransitionCallbackReturn.SUCCESS, TransitionCallbackReturn.FAILURE
ANY_LAW = "ct_controller"  # whichever law ct_controller runs


def laws_problem(values: dict) -> str | None:
    """Why follow_path.controller_laws cannot be served (a law no controller has), or None."""
    known = (ANY_LAW, *LAW_TYPES)
    unknown = [law for law in values["follow_path.controller_laws"] if law not in known]
    if unknown:
        return f"follow_path.controller_laws: unknown law {unknown[0]!r} (one of {list(known)})"
    return None


class FollowPathLifecycle(LifecycleNodeMixin):
    """The lifecycle of a node that serves follow_path (mixed in before rclpy's Node):
    ``start_lifecycle`` once the node is built. ``follow_path``: the FollowPathServer while
    configured, else None; ``lifecycle_problem``: why the last transition failed."""

    follow_path: FollowPathServer | None = None
    lifecycle_problem = ""

    def start_lifecycle(self, values: dict) -> None:
        """Managed (``lifecycle``): unconfigured, the lifecycle services up; else configured
        and active now (ConfigError with the reason if that fails)."""
        self._follow_path_values = values
        managed = values["lifecycle"]
        LifecycleNodeMixin.__init__(self, enable_communication_interface=managed)
        if managed:
            return
        for transition in (self.trigger_configure, self.trigger_activate):
            if transition() != SUCCESS:
                raise ConfigError(self.lifecycle_problem)

    def _transition_failed(self, step: str, reason: str) -> TransitionCallbackReturn:
        self.lifecycle_problem = f"{step} failed: {reason}"
        self.get_logger().error(self.lifecycle_problem)
        return FAILURE

    def on_configure(self, state) -> TransitionCallbackReturn:
        values = self._follow_path_values
        if not values["follow_path.enabled"]:
            return SUCCESS  # nothing to serve
        problem = laws_problem(values)
        if problem is not None:
            return self._transition_failed("configure", problem)
        try:
            self.follow_path = FollowPathServer(self, values)
        except (ConfigError, RuntimeError) as exc:  # rcl refusing the action server
            return self._transition_failed("configure", str(exc))
        return SUCCESS

    def on_activate(self, state) -> TransitionCallbackReturn:
        if self.follow_path is not None:
            self.follow_path.activate()
            self.get_logger().info("active: serving follow_path goals")
        return SUCCESS

    def on_deactivate(self, state) -> TransitionCallbackReturn:
        if self.follow_path is not None:
            self.follow_path.deactivate(f"{self.get_name()} deactivated")
            self.get_logger().info("inactive: follow_path goals are rejected")
        return SUCCESS

    def _release_follow_path(self) -> TransitionCallbackReturn:
        server, self.follow_path = self.follow_path, None
        if server is not None:
            server.deactivate(f"{self.get_name()} shutting down")
            server.destroy()
        return SUCCESS

    def on_cleanup(self, state) -> TransitionCallbackReturn:
        return self._release_follow_path()

    def on_shutdown(self, state) -> TransitionCallbackReturn:
        return self._release_follow_path()

    def on_error(self, state) -> TransitionCallbackReturn:
        return self._release_follow_path()

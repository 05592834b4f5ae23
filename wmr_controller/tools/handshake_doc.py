"""The lockstep handshake as docs/nodes.md states it (gen_docs writes it there): the public
protocol an outside program follows to take part in a lockstep run (a planner of your own).
The code it describes: wmr_sim/plant.py (the plant's side), runtime/lockstep.py and
nodes/lockstep.py (a participant's side)."""

from __future__ import annotations

from wmr_controller.common import topics
from wmr_controller.runtime.lockstep import READY_PERIOD

HANDSHAKE = f"""## Lockstep handshake

In a lockstep run (`plant_sim` with `clock_mode: lockstep`) robot time advances one sample
period T at a time, and only once every participant has said it is finished with the current
sample. A node of your own (a planner publishing `{topics.PLAN}`) takes part by following
these rules; `nav_client` is one (`nodes/nav_client_node.py`).

**Taking part.** Add the node's name to `plant_sim`'s `lockstep.participants` (or run
`scenario_params --planner NAME`, `scripts/run_closed_loop.sh --planner NAME`, which also set
`path_publisher`'s `lockstep.lag` to 0 so that it handles every sample's plans). The node runs
on robot time (`use_sim_time: true`).

**Messages.** Samples come on `{topics.CLOCK}` (`rosgraph_msgs/Clock`, best effort) and
`{topics.ODOM}` (`nav_msgs/Odometry`, reliable, depth 10), both stamped with the sample's robot
time t_k; a participant answers on `{topics.LOCKSTEP_ACK}` (`sensor_msgs/TimeReference`,
reliable, volatile, depth 100) with:

| field | value |
|---|---|
| `source` | the node's name, as listed in `lockstep.participants` |
| `header.frame_id` | `ready` or `allow` |
| `time_ref` | the robot time the node is finished through (ns precision) |
| `header.stamp` | the same time as `time_ref` |

**Order.**
1. Before t = 0: once the node has matched the plant's publishers (it sees a publisher on
   `{topics.CLOCK}` or `{topics.ODOM}`) and the readers of what it publishes (a planner:
   `path_publisher` subscribed to `{topics.PLAN}`), it publishes `ready` every
   {READY_PERIOD:g} s until the first sample arrives. `time_ref` of a `ready` is what it allows
   before any sample: -1 ns if the first sample (t = 0) must wait for it (a planner that plans
   at t = 0), 0 if not. `plant_sim` publishes t = 0 once every participant has said `ready`
   (and `lockstep_settle` later).
2. At each sample t_k (its `{topics.ODOM}` stamp): the node does its work for t_k, then
   publishes `allow` with `time_ref` = t_k. Robot time advances to t_k + T once every
   participant allowed t_k or later and the controller answered t_k. A planner that publishes
   a plan at t_k stamps it t_k (`header.stamp`) and allows t_k only after `path_publisher`
   answered it on `{topics.PLAN_STATUS}` (`values` key `stamp` equal to the plan's stamp): the
   plan then switches at the same sample in every run.
3. An `allow` may run ahead (allow t_k + n T when the node will not act before that), never
   back; repeating the last one tells the plant nothing.

**Timeouts.** `plant_sim` ends the run with an error naming the missing participants when a
sample's answers do not come within `lockstep.timeout` (3 s of wall time by default), or
before t = 0 when not everyone is ready within `lockstep.start_timeout` (30 s). A participant
should end itself when no new sample comes for its own silence timeout (our nodes:
`lockstep.silence_timeout`, 6 s) while it waits for nothing: the plant is gone.

**Outside the handshake.** A node that publishes `{topics.PLAN}` in a lockstep run without
publishing on `{topics.LOCKSTEP_ACK}` is named in a warning by `path_publisher`: robot time does
not wait for its plans, so when they take effect depends on the machine's load."""

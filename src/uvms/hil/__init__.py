"""Hardware-in-the-loop: the simulator's own stages in real time against a plant elsewhere.

* :class:`ControllerRuntime` runs a scenario's controller and actuation chain at T
  against a plant reached through a :class:`Transport`;
* :class:`PlantServer` serves a scenario's plant, disturbance and sensing
  (lock-step or wall-clock paced);
* :mod:`uvms.hil.protocol` is the wire format (``docs/hil.md``);
  :class:`UdpTransport` carries it over UDP, and any object with ``send(bytes)`` /
  ``recv(timeout)`` (a serial line, a vendor SDK) can replace it;
* :func:`wakeup_lateness` measures the machine's own floor: how late the
  controller's wait wakes with no work and no peer.

Example (two processes, or two threads)::

    from uvms.scenarios.loader import build, load_scenario
    from uvms.hil import ControllerRuntime, UdpTransport
    setup = build(load_scenario("paper-sim"))
    run = ControllerRuntime(setup, UdpTransport.connect("udp://127.0.0.1:9870")).run()
"""

from .common import HilError, Plan
from .plant import PlantServer
from .record import HilRun, write_run_dir
from .runtime import ControllerRuntime, wakeup_lateness
from .transport import Transport, UdpTransport

__all__ = [
    "ControllerRuntime",
    "HilError",
    "HilRun",
    "Plan",
    "PlantServer",
    "Transport",
    "UdpTransport",
    "wakeup_lateness",
    "write_run_dir",
]

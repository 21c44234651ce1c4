#!/usr/bin/env python3
"""A feedback-free motoneuron rate-code controller for the human preset, in plain rclpy.

It publishes on each muscle's ``<muscle>/alpha`` (std_msgs/Float64, spikes/s: the mean rate
of the muscle's motoneuron pool) the classical population code of primate ocular
motoneurons (Robinson 1970; Fuchs & Luschei 1970),

    R = max(0, R0 + d (k·θc + r·θ̇c))        d = +1 agonist of positive θ, −1 the other

for a coded eye trajectory θc(t): fixations at the targets of ``targets_deg``
([t0, θ0, t1, θ1, …], s and °) joined by a pulse–step, θc moving from the old to the new
target at constant speed over D = 2.2·A + 21 ms (Carpenter 1988; the code's choice, not
the plant's). It reads nothing back (no feedback) and imports nothing of muscle_ros.

Stepped graph (``muscle-ros up config/oculomotor_human.yaml --controller none``): one
message per tick for every tick that /clock has released, with the graph's data QoS
(KEEP_ALL, RELIABLE, liveliness MANUAL_BY_TOPIC), so the run is the offline one.

    python3 rate_code_controller.py --ros-args -p rate_hz:=1000.0 \\
        -p targets_deg:="[0.0, 0.0, 0.3, 10.0]"
"""
import sys

R0, K, R = 100.0, 4.75, 1.0        # spikes/s; per °; per °/s (mid-range published values)
MUSCLES = (("medial_rectus", 1), ("lateral_rectus", -1))


def rates(theta_deg, omega_deg_s, r0=R0, k=K, r=R, muscles=MUSCLES):
    """{muscle: R [spikes/s]} of the code for θc [°] and θ̇c [°/s]."""
    drive = k * theta_deg + r * omega_deg_s
    return {name: max(r0 + d * drive, 0.0) for name, d in muscles}


def coded(t, targets):
    """(θc [°], θ̇c [°/s]) at time t [s] for ``targets`` [(t_i, θ_i [°]), …]: held at each
    target, a constant-speed pulse–step of D = 2.2 A + 21 ms from the previous one."""
    theta, omega = targets[0][1], 0.0
    for t_i, goal in targets[1:]:
        if t < t_i:
            break
        amplitude = goal - theta
        duration = (2.2 * abs(amplitude) + 21.0) * 1e-3
        if t < t_i + duration:
            speed = amplitude / duration
            return theta + speed * (t - t_i), speed
        theta, omega = goal, 0.0
    return theta, omega


def main(argv=None):
    import rclpy
    from rclpy.node import Node
    from rclpy.qos import (DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile,
                           ReliabilityPolicy)
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Float64

    data_qos = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                          liveliness=LivelinessPolicy.MANUAL_BY_TOPIC)
    clock_qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                           reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.TRANSIENT_LOCAL)

    class RateCode(Node):
        def __init__(self):
            super().__init__("rate_code_controller")
            self.dt = 1.0 / self.declare_parameter("rate_hz", 1000.0).value
            flat = list(self.declare_parameter("targets_deg", [0.0, 0.0]).value)
            self.targets = list(zip(flat[0::2], flat[1::2]))
            self.code = (self.declare_parameter("R0", R0).value,
                         self.declare_parameter("k", K).value,
                         self.declare_parameter("r", R).value)
            self.pubs = {name: self.create_publisher(Float64, f"{name}/alpha", data_qos)
                         for name, _ in MUSCLES}
            self.tick = 0
            self.create_subscription(Clock, "/clock", self.on_clock, clock_qos)

        def on_clock(self, msg):
            released = round((msg.clock.sec * 1e9 + msg.clock.nanosec) / (self.dt * 1e9))
            while self.tick <= released:
                out = rates(*coded(self.tick * self.dt, self.targets), *self.code)
                for name, pub in self.pubs.items():
                    pub.publish(Float64(data=out[name]))
                self.tick += 1

    rclpy.init(args=argv)
    node = RateCode()
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, Exception):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main(sys.argv)

"""A custom CNS controller for muscle_ros: PI control on the angle read from the Spindle II
rates (compare muscle_ros.graph.cns, which adds gating, re-acquisition and more).
It imports only the public API, ``muscle_ros`` itself.

Run it in the CNS slot:   muscle-ros up config/oculomotor.yaml --controller my_controller/controller
or start it yourself:     muscle-ros up config/oculomotor.yaml --controller none
                          ros2 run my_controller controller --ros-args -p config:=<the YAML>

Only ``/<muscle>/alpha`` is required of a controller; this one also reads ``cns/target`` and
the II rates, and sends no γ (the spindles then read ``cns.gamma``).
"""
import math

from muscle_ros import SCALAR, TARGET_TOPIC, BlockNode, Port, cns_block, muscle_topics, spin

REST_RATE = 60.0           # pps to both muscles at zero command
ALPHA_MAX = 90.0           # pps: L0(α) is shortest near 92 pps, a stronger drive pulls less
KP, KI = 4000.0, 1500.0    # pps/rad, pps/(rad·s)
ESTIMATE_TAU_S = 0.1       # s: low-pass of the decoded angle


class PiController:
    """A block: ports, an initial state, initial outputs and a pure step. The angle comes
    from the default CNS's spindle decoder (muscle_ros.graph.cns); the control law is ours."""

    def __init__(self, config):
        self.name = "cns"
        self.muscles = config.muscles
        self.decoder = cns_block(config)                 # its decode() reads "<muscle>.ii"
        self.inputs = {"target": Port(TARGET_TOPIC, SCALAR, config.cns["targets"][0][1])}
        self.outputs = {}
        for m in self.muscles:
            topics = muscle_topics(m["name"])
            self.inputs[f"{m['name']}.ii"] = Port(topics["ii"], SCALAR)
            self.outputs[m["name"]] = Port(topics["alpha"], SCALAR)

    def initial_state(self):
        theta = self.decoder.initial_angle
        return theta, theta, 0.0                         # (decoded, low-passed θ̂ [rad], ∫e dt)

    def commands(self, u):
        return {m["name"]: min(max(REST_RATE + m["direction"] * u, 0.0), ALPHA_MAX)
                for m in self.muscles}

    def initial_outputs(self, state):
        return self.commands(0.0)

    def step(self, state, inputs, dt):
        decoded, estimate, integral = state
        decoded, _ = self.decoder.decode(inputs, decoded)
        estimate += (decoded - estimate) * -math.expm1(-dt / ESTIMATE_TAU_S)
        error = inputs["target"] - estimate
        u = KP * error + KI * (integral + error * dt)
        if abs(u) < ALPHA_MAX - REST_RATE:               # anti-windup: integrate unclipped
            integral += error * dt
        return (decoded, estimate, integral), self.commands(u)


def main(argv=None):
    raise SystemExit(spin(lambda: [BlockNode("cns", builder=PiController)], argv))


if __name__ == "__main__":
    main()

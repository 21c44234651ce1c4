"""A custom CNS controller for muscle_ros in ~40 lines: proportional control on the angle
read from the Spindle II rates, with no gating, no integral (compare muscle_ros.graph.cns).

Run it in the CNS slot:   muscle-ros up config/oculomotor.yaml --controller <this executable>
or start it yourself:     muscle-ros up config/oculomotor.yaml --controller none
                          ros2 run my_controller controller --ros-args -p config:=<the YAML>
"""
from muscle_ros.graph.blocks import SCALAR, TARGET_TOPIC, Port, muscle_topics
from muscle_ros.nodes.block_node import BlockNode
from muscle_ros.nodes.common import declare_config, spin

GAIN = 3000.0          # pps per rad of angle error
REST_RATE = 60.0       # pps to both muscles at zero error


class ProportionalController:
    """A block: ports, an initial state, initial outputs and a pure step."""

    def __init__(self, config):
        self.name = "cns"
        self.muscles = config.muscles
        self.inputs = {"target": Port(TARGET_TOPIC, SCALAR)}
        self.outputs = {}
        for m in self.muscles:
            topics = muscle_topics(m["name"])
            self.inputs[m["name"]] = Port(topics["ii"], SCALAR)
            self.outputs[m["name"] + ".alpha"] = Port(topics["alpha"], SCALAR)
            self.outputs[m["name"] + ".gamma"] = Port(topics["gamma"], SCALAR)
        s = config.spindle
        self.mm, self.ref, self.radius = s["optimal_length_mm"], s["reference_length"], config.eye["radius"]

    def initial_state(self):
        return None

    def commands(self, u):
        out = {}
        for m in self.muscles:
            out[m["name"] + ".alpha"] = min(max(REST_RATE + m["direction"] * u, 0.0), 90.0)
            out[m["name"] + ".gamma"] = 0.0
        return out

    def initial_outputs(self, state):
        return self.commands(0.0)

    def step(self, state, inputs, dt):
        # II at a hold reads 4.334 pps/mm × (stretch − 2.5 mm) (Table 6): invert for θ
        angles = []
        for m in self.muscles:
            stretch = inputs[m["name"]] / 4.334 + 2.5
            length = self.ref + stretch / self.mm
            angles.append((m["neutral_length"] - length) / (m["direction"] * self.radius))
        error = inputs["target"] - sum(angles) / len(angles)
        return state, self.commands(GAIN * error)


class ControllerNode(BlockNode):
    def __init__(self):
        super().__init__("cns")
        config = declare_config(self)
        self.attach(ProportionalController(config), config)


def main(argv=None):
    raise SystemExit(spin(lambda: [ControllerNode()], argv))


if __name__ == "__main__":
    main()

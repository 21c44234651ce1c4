"""`muscle` executable: one muscle, α [pps] → state (L [L/L_o], L̇, F [F/F_o]).

    ros2 run muscle_ros muscle --ros-args -r __node:=medial_rectus -p muscle:=medial_rectus
"""
from ..graph.build import muscle_block
from .block_node import BlockNode
from .common import declare_config, spin


class MuscleNode(BlockNode):
    def __init__(self):
        super().__init__("muscle")
        config = declare_config(self)
        name = self.declare_parameter("muscle", config.muscles[0]["name"]).value
        self.attach(muscle_block(config, name), config)


def main(argv=None):
    raise SystemExit(spin(lambda: [MuscleNode()], argv))


if __name__ == "__main__":
    main()

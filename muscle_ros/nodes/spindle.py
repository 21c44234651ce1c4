"""`spindle` executable: Ia and II afferents of one muscle → firing rates [pps].

    ros2 run muscle_ros spindle --ros-args -r __node:=medial_rectus_spindle -p muscle:=medial_rectus
"""
from ..graph.build import spindle_block
from .block_node import BlockNode
from .common import declare_config, spin


class SpindleNode(BlockNode):
    def __init__(self):
        super().__init__("spindle")
        config = declare_config(self)
        name = self.declare_parameter("muscle", config.muscles[0]["name"]).value
        self.attach(spindle_block(config, name), config)


def main(argv=None):
    raise SystemExit(spin(lambda: [SpindleNode()], argv))


if __name__ == "__main__":
    main()

"""`cns` executable: the default CNS controller (spindle feedback only, docs/control.md).

    ros2 run muscle_ros cns
"""
from ..graph.build import cns_block
from .block_node import BlockNode
from .common import declare_config, spin


class CnsNode(BlockNode):
    def __init__(self):
        super().__init__("cns")
        config = declare_config(self)
        self.attach(cns_block(config), config)


def main(argv=None):
    raise SystemExit(spin(lambda: [CnsNode()], argv))


if __name__ == "__main__":
    main()

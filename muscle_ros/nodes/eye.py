"""`eye` executable: the eyeball plant of Eq. 11, muscle forces → /eye/joint_states (θ, ω, τ).

    ros2 run muscle_ros eye
"""
from ..graph.build import eye_block
from .block_node import BlockNode
from .common import declare_config, spin


class EyeNode(BlockNode):
    def __init__(self):
        super().__init__("eye")
        config = declare_config(self)
        self.attach(eye_block(config), config)


def main(argv=None):
    raise SystemExit(spin(lambda: [EyeNode()], argv))


if __name__ == "__main__":
    main()

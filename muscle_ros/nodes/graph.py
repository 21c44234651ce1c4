"""`graph` executable: every node of the loop in one process (``run.layout: single``).

Same nodes, same topics, one SingleThreadedExecutor: no inter-process hops on 2 cores.
"""
from ..graph.build import plant_blocks, cns_block
from .block_node import BlockNode
from .common import spin
from .conductor import Conductor


def main(argv=None):
    def make():
        conductor = Conductor()
        config = conductor.config
        blocks = [b for b in plant_blocks(config) if b.name != "target"]
        if config.run["controller"] == "cns":
            blocks.insert(0, cns_block(config))
        nodes = [BlockNode(b.name).attach(b, config) for b in blocks]
        return [conductor, conductor.target, *nodes]
    raise SystemExit(spin(make, argv))


if __name__ == "__main__":
    main()

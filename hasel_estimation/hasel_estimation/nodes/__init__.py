"""The estimator node (rclpy). :func:`main` is its executable ``hasel_estimator``."""
import os


def main(args=None) -> int:
    """Start the estimator node (:mod:`.estimator_node`).

    BLAS threads fight the filter's 20x20 algebra on small machines (10 times
    slower), and OpenBLAS reads ``OPENBLAS_NUM_THREADS`` when numpy loads: so the
    default of one thread is set here, before the node's module (and numpy) is
    imported, unless the environment says otherwise.
    """
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    from .estimator_node import main as node_main
    return node_main(args)

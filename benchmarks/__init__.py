"""CloneMotion's benchmark runner: ``python -m benchmarks`` or ``clonemotion bench``.

Each suite module has ``run(corpus) -> list[Figure]``; the runner prints one figure a line as
``name: value unit`` and can write them all to JSON.
"""

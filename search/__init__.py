"""Search (installed as ``tamp.search``): batched CEM over skill parameters (``cem``, with the reach walk in
``walk``), the exhaustive subgoal graph search (``graph``), the cost-bounded deepening that ``tamp plan`` uses by
default (``cost``) with its clearing steps (``clearing``), and the physics-in-the-loop rollout baseline
(``physics``).
"""

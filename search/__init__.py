"""Search: the subgoal graph search with batched CEM over skill parameters.

Not written yet: it arrives with the planner (``tamp plan``). The package
exists so that the install layout (``tamp.search``) is fixed from the start.
"""

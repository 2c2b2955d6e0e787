"""Everything that runs a time loop: compiled kernels and the Python driver around them.

The redesign of issue 11 moves the loops here step by step; so far: :mod:`.driver` (chunked
runs with a progress bar and Ctrl-C).
"""

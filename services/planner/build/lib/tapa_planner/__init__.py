"""TaPA planner: grounded task plans from llama.cpp on the CPU."""

import os

# llama.cpp's CPU backend runs its threads with OpenMP (libgomp), whose default is to spin
# while waiting. On cores shared with other processes two spinning threads wait on each
# other for whole scheduler slices: measured at load 8 on 2 cores, 0.5 tok/s with spinning
# and 15.8 tok/s with passive waiting (1 thread: 11.9). libgomp reads this when it is loaded,
# i.e. on the first `import llama_cpp`, which every module of this package comes after.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

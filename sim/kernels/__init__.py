"""numba kernels: plain functions over arrays, apart from the solver classes that call them."""

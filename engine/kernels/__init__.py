"""One physics term per module: small pure njit kernels over arrays, each writing only row i."""

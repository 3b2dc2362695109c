"""Shared plumbing for the runtime and derive: jobs that several modules do, each done once here.

`rrr_sym._core.signals` sets every signal handler of the package (Ctrl-C and SIGTERM);
`rrr_sym._core.ipopt` runs an IPOPT solve that SIGINT and SIGTERM stop at the end of an iteration;
`rrr_sym._core.linalg` holds the LDL^T solve that derive's generated CasADi functions and the folded ones share.
"""

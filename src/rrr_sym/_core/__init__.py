"""Shared plumbing for the runtime and derive: jobs that several modules do, each done once here.

`rrr_sym._core.validate` checks arguments (numbers, vectors, states, choices) with one-line messages;
`rrr_sym._core.files` writes files atomically and output folders in one move, and reads TOML;
`rrr_sym._core.text` lays out plain-text tables;
`rrr_sym._core.signals` sets every signal handler of the package (Ctrl-C and SIGTERM);
`rrr_sym._core.ipopt` runs an IPOPT solve that SIGINT and SIGTERM stop at the end of an iteration;
`rrr_sym._core.linalg` holds the LDL^T solve that derive's generated CasADi functions and the folded ones share.
"""

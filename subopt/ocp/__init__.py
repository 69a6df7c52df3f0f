"""The optimal-control problem (the paper's eq. 15): definition, transcriptions, solvers."""

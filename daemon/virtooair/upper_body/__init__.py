"""The live upper-body estimate: inputs checks, learned IK + CCD, held poses."""

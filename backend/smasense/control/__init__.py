"""Control: the hard trip now; the affine thermal model, supervisor and babbling plans beside it."""

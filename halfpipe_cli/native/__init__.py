"""The compiled model: the cffi build and its cache (`build`), the hand-written C that
integrates and finds events (`csrc/`), and one BLAS thread for the small dense solves
(`blas`)."""

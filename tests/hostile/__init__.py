"""The hostile-input corpus (``make_corpus``) and its batch runner (``run_cases``)."""

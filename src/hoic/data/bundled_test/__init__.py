"""Bundled test sequences of the default synthetic benchmark (``<object>_test_<k>.npz``)."""

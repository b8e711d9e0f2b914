"""Placeholder replaced by the postfilter implementation (in progress)."""


def postfilter_pass(*args):
    raise NotImplementedError

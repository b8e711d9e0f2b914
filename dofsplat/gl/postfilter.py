"""Placeholder replaced by the postfilter implementation (in progress)."""


class PostfilterPass:
    pass

"""Results: :class:`~seqcvx.Result` and its :class:`~seqcvx.Status`, the iteration's log, the figures, and the
files (one ``.npz`` archive, a problem's data without its code, :func:`~seqcvx.load_result`, JSON-ready data).

It may import :mod:`seqcvx.problem`, :mod:`seqcvx.transcription` and :mod:`seqcvx.errors`; nothing of the iteration.
"""

__all__: list[str] = []

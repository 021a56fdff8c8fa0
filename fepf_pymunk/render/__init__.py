"""Layer 5, ``render``: pictures of flights — frames on a pygame Surface (``frames``,
``viewport``; the only place that imports pygame), H.264 video through ffmpeg
(``video``) and matplotlib plots (``plots``).

May import: ``util``, ``world``, ``fuzzy``, ``simulation``, ``controllers``.
"""

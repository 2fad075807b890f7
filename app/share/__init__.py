"""Share a run: a static replay folder anyone can open, a zip of it, and MP4 / GIF videos.

- :mod:`.replay`: replays drawn by the app's own drawing code and recorded as ``.viser``
  files (a knotting run, or the live scene's insertion), with the step caption.
- :mod:`.folder`: the folder (viser client, recording, index page), written or zipped.
- :mod:`.video`: frames rendered by a browser (``get_render``), encoded to MP4 / GIF.
- :mod:`.gui`: the timeline panel's *Export replay (.zip)* and *Export video (MP4)*, and the
  main panel's *Export insertion replay (.zip)*.
- :mod:`.cli`: ``knotfield share RUN.json --out DIR [--video FILE.mp4] [--gif FILE.gif]``.
"""

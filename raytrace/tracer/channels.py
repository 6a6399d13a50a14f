"""The channels a render writes, in the order they are written (EXR layer.channel names).

One list for both render paths: the fused kernel of algebraic scenes writes ``CHANNELS``;
the wavefront of scenes with patches writes ``CHANNELS + PATCH_CHANNELS``.
"""

CHANNELS = ("R", "G", "B", "A", "Z", "N.X", "N.Y", "N.Z", "P.X", "P.Y", "P.Z", "id.surface",
            "diag.roots", "diag.resolved")
PATCH_CHANNELS = ("uv.U", "uv.V", "id.patch", "curv.K", "curv.H", "diag.undecided",
                  "diag.band")

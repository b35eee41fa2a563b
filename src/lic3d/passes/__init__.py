"""The GPU passes, siblings over :mod:`lic3d.gpu`: ray casting (:mod:`.raycast`), LIC at points
(probe, trace, LIC volume: :mod:`.points`) and empty-space skipping (:mod:`.empty_space`, whose
brick grid the ray caster reads and whose layer pass runs before it). :mod:`.bind` sets the
uniforms of each shader include. A new renderer (texture slicing) is one more sibling that
reuses ``bind`` and the programs' variant types.
"""

"""assets: humanoid MJCF from a skeleton, object bodies from meshes, the scene (Table S.1)."""

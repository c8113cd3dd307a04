"""The virtual four-post rig: any vehicle topology config integrated in time (`hiscli.rig.post.equations`)."""

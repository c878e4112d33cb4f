guise_stage(render PUBLIC guise_core guise_avatar)

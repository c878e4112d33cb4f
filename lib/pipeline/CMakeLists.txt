# dlib: the quality benchmark's independent landmarker (quality.cpp), plain dlib rather
# than the tracker.
guise_stage(pipeline PUBLIC guise_core guise_io guise_render guise_track guise_avatar guise_transfer guise_config
            PRIVATE dlib::dlib)

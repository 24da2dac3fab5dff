"""Recognition, prediction, online (streaming) recognition and dwell timing. May import:
hprnnpb.nn, hprnnpb.data, hprnnpb.paper, hpcommon."""

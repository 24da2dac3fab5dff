"""Recognition, prediction, online (streaming) recognition, its surprise and lesions, and
dwell timing. May import: hprnnpb.nn, hprnnpb.data, hprnnpb.paper, hpcommon."""

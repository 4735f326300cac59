"""A sweep's trials on Ray: the head that places and watches them (`head`), starting or
joining Ray (`connect`), and a trial's folder on the node that runs it (`node`)."""

"""Set-up shared by every test session."""

import signal

# A shell that starts a job in the background (`cmd &`, nohup, some CI runners) makes it ignore
# SIGINT, and an ignored signal stays ignored across exec: the programs the tests interrupt
# with SIGINT (learner train, learner play --view) would never hear it, and run on to their
# end. A handler here makes every child start with SIGINT at its default (a handled signal
# is reset by exec; an ignored one is not).
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

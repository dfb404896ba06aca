# Parameters of the demo talker, in any namespace (`/**/talker`).
/**/talker:
  ros__parameters:
    message: plume
    rate_hz: 5.0
    diagnostics:
      period_s: 2.0

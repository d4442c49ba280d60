"""Running a daemon as a service: the systemd notification protocol and the Prometheus endpoint.

:mod:`acn_mw.service.sd_notify` tells systemd when a daemon is ready, stopping, and still
turning (the watchdog); :mod:`acn_mw.service.metrics` serves a daemon's counters to Prometheus.
Both are used by the daemons (``acn-node``, ``acn perceiver``, ``acn router``); they import
no layer and nothing imports them but the daemons and their commands.
"""

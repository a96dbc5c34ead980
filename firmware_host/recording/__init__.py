"""Recording (issue 7): the recorder process and its loop-side feed, MCAP schemas,
rotation, torn-file recovery, reading back, ``log info`` figures and plots.

The control loop uses :class:`~firmware_host.recording.recorder.Recorder` with a
:class:`~firmware_host.recording.records.RecordLayout`; replay and the log tools use
:func:`~firmware_host.recording.reader.read_recording`. Submodules are imported where
they are used, so that the recorder process loads only what it needs.
"""

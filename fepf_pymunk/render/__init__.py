"""Pictures of flights: the only place that imports pygame (frames) or talks to ffmpeg (video)."""

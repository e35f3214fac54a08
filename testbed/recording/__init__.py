"""What a run leaves for people to look at: the off-screen camera, overlays, video files, the
video and stills recorders (observers of the loop) and the plots. Nothing here changes a run."""

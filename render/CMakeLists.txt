# Stage library and tools: see the stage's issue. Nothing is built here yet.

"""Frame ranges that survive a farm: each frame committed with its own manifest as soon as it
is complete, a batch summary rewritten after every frame, resume, progress reporting, a lock
on the output folder, local worker processes and Dask for many machines."""

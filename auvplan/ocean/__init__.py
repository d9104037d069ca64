"""Ocean data: CF ingest, time frames, RankGauss, regridding, the tracer model and the synthetic ocean.

numpy/scipy/xarray only; nothing here imports torch.
"""

"""Seeing a wheeled robot: a meshcat scene, shown live or written into one HTML file, and plots of a run.

The modules, in the manner of Pinocchio's ``visualize`` package:

* :mod:`~krang_dyn.viz.scene`: what is drawn and where (:class:`~krang_dyn.viz.scene.Scene`,
  :class:`~krang_dyn.viz.scene.Camera`);
* :mod:`~krang_dyn.viz.playback`: the time series shown, read from a result file
  (:func:`~krang_dyn.viz.playback.load_result`) and interpolated in time;
* :mod:`~krang_dyn.viz.html_export`: a self-contained HTML page
  (:func:`~krang_dyn.viz.html_export.export_html`);
* :mod:`~krang_dyn.viz.server`: a live view on a loopback-only server
  (:class:`~krang_dyn.viz.server.Viewer`);
* :mod:`~krang_dyn.viz.plots`: matplotlib figures of a simulation result.
"""

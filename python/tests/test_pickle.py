"""Results pickle (Dask ships them between processes): round trips of a solve, a detection and a
registration, and skyreg.solve mapped over files by a real Dask cluster of 2 local workers."""

import json
import os
import pickle

import numpy as np
import pytest

import skyreg


def assert_same_columns(a, b, names):
    for name in names:
        x, y = np.asarray(getattr(a, name)), np.asarray(getattr(b, name))
        assert x.dtype == y.dtype and np.array_equal(x, y), name


@pytest.fixture(scope="module")
def solved(small):
    return skyreg.solve(str(small / "small_e1.fits"))


def test_solve_result_round_trip(solved):
    assert solved.solved
    back = pickle.loads(pickle.dumps(solved))
    assert type(back) is skyreg.SolveResult
    assert back.document == solved.document
    assert back.attitude.ra_deg == solved.attitude.ra_deg
    assert back.wcs_cards() == solved.wcs_cards()
    assert back.field.to_dict() == solved.field.to_dict()
    assert_same_columns(back.stars, solved.stars, ["measured_u_px", "predicted_v_px", "outlier",
                                                   "residual_px", "catalog_index", "id", "name"])
    # Nested records pickle on their own too (a Record of the attitude, a list of estimates).
    assert pickle.loads(pickle.dumps(solved.attitude)).to_dict() == solved.attitude.to_dict()


def test_star_columns_are_cached_read_only_views(small, solved):
    assert solved.stars is solved.stars
    assert solved.stars.measured_u_px is solved.stars.measured_u_px
    det = skyreg.detect(str(small / "small_e1.fits"))
    assert det.u_px is det.u_px and det.flags is det.flags
    with pytest.raises(ValueError):
        det.u_px[0] = 0.0  # shared: read-only
    with pytest.raises(ValueError):
        solved.stars.residual_px[0] = 0.0


def test_detection_result_round_trip(small):
    det = skyreg.detect(str(small / "small_e1.fits"))
    assert len(det) > 100
    back = pickle.loads(pickle.dumps(det))
    assert type(back) is skyreg.DetectionResult and len(back) == len(det)
    assert_same_columns(back, det, ["u_px", "v_px", "position_sigma_px", "flux_adu",
                                    "flux_sigma_adu", "peak_adu", "background_adu", "snr",
                                    "detection_sigma", "fwhm_px", "ellipticity", "theta_rad",
                                    "area_px", "flags"])
    assert back.summary.brief_report() == det.summary.brief_report()
    assert back.summary.noise_adu == det.summary.noise_adu
    assert back.summary.candidates_dropped == det.summary.candidates_dropped
    summary = pickle.loads(pickle.dumps(det.summary))
    assert summary.psf_fwhm_px == det.summary.psf_fwhm_px and summary.message == det.summary.message


def test_registration_round_trip(small):
    reg = skyreg.register(str(small / "rig.json"))
    back = pickle.loads(pickle.dumps(reg))
    assert type(back) is skyreg.RegistrationResult
    assert json.dumps(back.to_dict(), sort_keys=True) == json.dumps(reg.to_dict(), sort_keys=True)
    assert back.summary.success == reg.summary.success


def test_dask_maps_solve_over_files(small, solved):
    distributed = pytest.importorskip("distributed")
    files = sorted(str(p) for p in small.glob("small_e*.fits"))
    assert len(files) == 2
    files = files * 2  # 4 tasks over 2 workers
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None, scheduler_port=0,
                                  host="127.0.0.1") as cluster, \
            distributed.Client(cluster) as client:
        results = client.gather(client.map(skyreg.solve, files, pure=False))
        pids = set(client.run(os.getpid).values())
    assert len(pids) == 2 and os.getpid() not in pids
    assert all(type(r) is skyreg.SolveResult and r.solved for r in results)
    e1 = [r for f, r in zip(files, results) if f.endswith("small_e1.fits")]
    for r in e1:  # the same solution as the local solve, to the last bit
        assert r.document["attitude"] == solved.document["attitude"]
        assert np.array_equal(r.stars.measured_u_px, solved.stars.measured_u_px)

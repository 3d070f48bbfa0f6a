"""The numba cache guard: cache files built from other model sources are dropped."""
from af_hemo_ros.model.jit_cache import STAMP_NAME, ensure_fresh_cache, sources_digest


def _cache_file(d, name='integrator.integrate_beat-1.py311.nbi'):
    path = d / '__pycache__' / name
    path.parent.mkdir(exist_ok=True)
    path.write_bytes(b'compiled')
    return path


def test_stale_cache_files_are_dropped_only_when_a_source_changes(tmp_path):
    (tmp_path / 'heart.py').write_text('x = 1\n')
    (tmp_path / 'integrator.py').write_text('from heart import x\n')
    first = _cache_file(tmp_path)
    assert ensure_fresh_cache(tmp_path) is True          # no stamp yet: unknown origin, dropped
    assert not first.exists()
    assert (tmp_path / '__pycache__' / STAMP_NAME).read_text() == sources_digest(tmp_path)
    kept = _cache_file(tmp_path)
    assert ensure_fresh_cache(tmp_path) is False         # same sources: the cache is used
    assert kept.exists()
    (tmp_path / 'heart.py').write_text('x = 2\n')        # a callee in another file changes
    assert ensure_fresh_cache(tmp_path) is True
    assert not kept.exists()
    assert ensure_fresh_cache(tmp_path) is False


def test_the_model_package_cache_is_stamped_with_its_sources():
    import af_hemo_ros.model as model
    from af_hemo_ros.model.jit_cache import MODEL_DIR
    assert model.__file__.startswith(str(MODEL_DIR))
    stamp = MODEL_DIR / '__pycache__' / STAMP_NAME
    assert stamp.read_text() == sources_digest()

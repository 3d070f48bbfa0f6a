"""The bedside-monitor page in a real headless Chromium (Debian's chromium, driven by playwright).

A patient, the Foxglove server and `af-hemo monitor` run as subprocesses; the page gets its
data from the server like any browser would. The screenshot goes to build/monitor_screenshot.png
(docs/monitor.png is a copy of one of these, for the README).
"""
from __future__ import annotations

import os
import shutil
import urllib.error
import urllib.request
from pathlib import Path

import pytest

from af_hemo_ros.ros.node_parameters import SPECS
from dashboard_helpers import patients_and_bridge

CHROMIUM = shutil.which('chromium') or '/usr/bin/chromium'
CHROMIUM_ARGS = ['--headless', '--no-sandbox', '--disable-gpu', '--disable-background-networking',
                 '--disable-component-update', '--disable-sync', '--no-first-run']
SCREENSHOT = Path(__file__).resolve().parent.parent / 'build' / 'monitor_screenshot.png'

playwright = pytest.importorskip('playwright.sync_api')
if not os.path.exists(CHROMIUM):
    pytest.fail(f'{CHROMIUM} is missing: `make setup-test` installs Debian\'s chromium', pytrace=False)


@pytest.fixture(scope='module')
def served():
    with patients_and_bridge(patients=(('', True), ('/bed1', False)), monitor=True) as (url, page_url, procs):
        yield url, page_url, procs


@pytest.fixture(scope='module')
def browser():
    with playwright.sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        try:
            yield b
        finally:
            b.close()


@pytest.fixture
def page(browser, served):
    page = browser.new_page(viewport={'width': 1280, 'height': 720})
    errors = []
    page.on('pageerror', lambda exc: errors.append(str(exc)))
    page.goto(served[1])
    yield page
    page.close()
    assert not errors, f'JavaScript errors on the page: {errors}'


def test_only_the_page_files_are_served(served):
    base = served[1]
    with urllib.request.urlopen(base + '/') as r:
        assert r.status == 200 and b'bedside monitor' in r.read()
        assert "default-src 'self'" in r.headers['Content-Security-Policy']
    for bad in ('/../setup.py', '/server.py', '/static/../server.py', '/nothing'):
        with pytest.raises(urllib.error.HTTPError) as exc:
            urllib.request.urlopen(base + bad)
        assert exc.value.code == 404


def test_page_shows_live_numerics_and_waveforms(page):
    hr = page.locator('#hr-beat')
    # both patients listed and /virtual_patient shown (the page switches to it once it appears)
    page.wait_for_function("() => document.querySelectorAll('#patient-select option').length === 2 "
                           "&& document.getElementById('patient-select').value === '/virtual_patient'",
                           timeout=30000)
    # the first beat arrives within a beat or two of connecting
    page.wait_for_function("() => document.getElementById('hr-beat').textContent !== '--'", timeout=20000)
    first = hr.text_content()
    # AF: every beat has its own rate, so the beat HR numeric changes within 3 s
    page.wait_for_function(f"() => document.getElementById('hr-beat').textContent !== '{first}'",
                           timeout=3000)
    assert 30 <= int(hr.text_content()) <= 200
    syst, dias = (int(v) for v in page.locator('#bp').text_content().split('/'))
    assert 40 < dias < syst < 250
    assert page.locator('#rhythm').text_content() == 'af'
    assert float(page.locator('#co').text_content()) > 0
    assert sorted(page.locator('#patient-select option').all_text_contents()) == [
        '/bed1/virtual_patient', '/virtual_patient']
    assert 'connected' in page.locator('#connection').text_content()
    # waveforms are drawn: the arterial trace canvas has coloured pixels
    lit = page.evaluate("""() => {
        const c = document.querySelector('.trace[data-signal="p_sas"] canvas');
        const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
        let n = 0; for (let i = 0; i < d.length; i += 4) if (d[i] > 200 && d[i + 1] < 120) n++;
        return n; }""")
    assert lit > 200
    # screenshot once a whole sweep (8 s) is on screen
    page.wait_for_function("() => { const s = window.monitor.traces[0].samples; "
                           "return s.length > 0 && s[s.length - 1][0] - s[0][0] > 7.9; }", timeout=20000)
    SCREENSHOT.parent.mkdir(exist_ok=True)
    page.screenshot(path=str(SCREENSHOT))
    assert SCREENSHOT.stat().st_size > 10_000


def test_met_change_on_the_page_reaches_the_node_and_a_refusal_shows_why(page, served):
    page.wait_for_function("() => window.monitor.counts.state > 0", timeout=20000)
    page.select_option('#patient-select', '/bed1/virtual_patient')
    page.fill('#met-input', '4')
    page.click('#met-set')
    page.wait_for_function("() => document.getElementById('control-result').textContent.includes('accepted')",
                           timeout=10000)
    assert 'MET 1 -> 4' in page.locator('#control-result').text_content()
    # the node took it: its next beats (shown on the page from ~/state) carry MET 4
    page.wait_for_function("() => document.getElementById('met').textContent === '4.0'", timeout=20000)
    page.fill('#met-input', '20')
    page.click('#met-set')
    page.wait_for_function("() => document.getElementById('control-result').textContent.includes('refused')",
                           timeout=10000)
    text = page.locator('#control-result').text_content()
    assert 'met' in text.lower() and '8' in text
    assert page.locator('#control-result').get_attribute('class') == 'result refused'
    page.fill('#hr-input', '80')
    page.click('#hr-set')
    page.wait_for_function("() => document.getElementById('control-result').textContent.includes('accepted')",
                           timeout=10000)
    assert page.locator('#met').text_content() == '4.0'       # the refusal changed nothing
    assert SPECS['met'].check(20.0)                              # (20 really is out of range)


def test_page_cdr_codec_agrees_with_rclpy(page):
    """cdr.js decodes what rclpy serialises (arrays, strings, nested Time) and encodes what
    rclpy reads back as the same message, from the same schema text the server advertises."""
    import base64

    from rclpy.serialization import deserialize_message, serialize_message

    from af_hemo_msgs.msg import PatientInfo, WaveformChunk
    from af_hemo_msgs.srv import SetHeartRate
    from af_hemo_ros.recording.schema import message_definition, service_definitions
    from builtin_interfaces.msg import Time

    cases = [
        (WaveformChunk(sample_rate_hz=500.0, first_sample_index=2**40 + 3, p_lv=[1.5, -2.25, 3e3],
                       v_lv=[120.0], theta_mi=[]), message_definition('af_hemo_msgs/msg/WaveformChunk')),
        (PatientInfo(model_name='Korakianitis-Shi', seed=7, epoch=Time(sec=1_700_000_000, nanosec=5),
                     signal_names=['p_lv', 'v_lv', ''], parameter_values=[0.1, 0.2],
                     parameters_yaml='a: 1\nb: "µ"'), message_definition('af_hemo_msgs/msg/PatientInfo')),
        (SetHeartRate.Request(heart_rate_bpm=80.0, ramp_s=2.5, hold=True),
         service_definitions('af_hemo_msgs/srv/SetHeartRate')[0]),
    ]
    for msg, definition in cases:
        payload = serialize_message(msg)
        decoded, again = page.evaluate("""async ([name, schema, b64]) => {
            const m = await import('/cdr.js');
            const bytes = Uint8Array.from(atob(b64), (c) => c.charCodeAt(0));
            const defs = m.parseDefinitions(name, schema);
            const obj = new m.CdrReader(defs).read(bytes);
            const out = new m.CdrWriter(defs).write(obj);
            return [obj, btoa(String.fromCharCode(...out))];
        }""", [definition.name, definition.data.decode(), base64.b64encode(payload).decode()])
        # (padding bytes differ: Fast-CDR leaves them uninitialised)
        assert deserialize_message(base64.b64decode(again), type(msg)) == msg, definition.name
        for field in msg.get_fields_and_field_types():
            value = getattr(msg, field)
            if hasattr(value, 'sec'):
                assert decoded[field] == {'sec': value.sec, 'nanosec': value.nanosec}
            elif hasattr(value, 'stamp'):
                continue
            else:
                expected = list(value) if not isinstance(value, (str, float, int, bool)) else value
                assert decoded[field] == expected, (definition.name, field)
